<?xml version="1.0" encoding="UTF-8"?>
<!-- The crash double's Model Exchange build for the isolation tests (the C source is
     ../isocrash/isocrash.c, shared with the co-simulation builds). fault (Integer parameter)
     picks how it dies, where in which call, fail_time when. -->
<fmiModelDescription fmiVersion="2.0" modelName="isocrash" guid="{5d0c7e93-2b41-4f6a-8c3d-91e4a7b0f258}"
  description="FMI 2.0 ME crash injection: segfault, abort, exit, endless loop in GetDerivatives, initialisation or GetReal"
  generationTool="hand-written (Newt tests/doubles/crash_fmus)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="isocrash" needsExecutionTool="false" completedIntegratorStepNotNeeded="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="1"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.1"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="u" valueReference="0" causality="input" variability="continuous" description="input, added to y">
      <Real unit="m" start="0.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated" description="x + u">
      <Real unit="m"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="fail_time" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="GetDerivatives and GetReal faults strike once the time is past this">
      <Real unit="s" start="1e300"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="x" valueReference="4" causality="local" variability="continuous" initial="calculated" description="the FMU's time as a state (x' = 1), the start time initially">
      <Real unit="s"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="der(x)" valueReference="5" causality="local" variability="continuous" initial="calculated" description="1">
      <Real unit="1" derivative="4"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="fault" valueReference="0" causality="parameter" variability="fixed" initial="exact"
      description="0 none, 1 segmentation fault, 2 abort(), 3 exit(3), 4 hang (never returns)">
      <Integer start="0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="where" valueReference="1" causality="parameter" variability="fixed" initial="exact"
      description="1 fmi2ExitInitializationMode, 2 fmi2GetReal, 3 fmi2GetDerivatives">
      <Integer start="3"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1 4" dependenciesKind="constant fixed"/></Outputs>
    <Derivatives><Unknown index="5" dependencies=""/></Derivatives>
    <InitialUnknowns><Unknown index="2" dependencies="1"/><Unknown index="4" dependencies=""/><Unknown index="5" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
