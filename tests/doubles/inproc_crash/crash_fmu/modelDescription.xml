<?xml version="1.0" encoding="UTF-8"?>
<!-- The crash double's build for the in-process fault tests (the C source is
     ../../crash_fmus/isocrash/isocrash.c, shared with the isolation tests' builds; U_GAIN 0.5).
     mode picks the fault (segfault, abort, exit, hang), where the FMI call, fail_time when. -->
<fmiModelDescription fmiVersion="2.0" modelName="crash_fmu" guid="{8f2d4c1a-6b3e-4e7a-9c05-1d2e3f4a5b6c}"
  description="FMI 2.0 CS crash double: segfault, abort, exit or hang in doStep, initialisation or getReal"
  generationTool="hand-written (Newt tests/doubles/inproc_crash)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="crash_fmu" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.1"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="u" valueReference="0" causality="input" variability="continuous" description="input, half of it added to y">
      <Real unit="m" start="0.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated" description="0.5 u + time at the end of the last step">
      <Real unit="m"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="fail_time" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="the fault strikes in the first call (of the kind 'where' names) after this time">
      <Real unit="s" start="1e300"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="delay" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="wall-clock delay in every fmi2DoStep">
      <Real unit="s" start="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="mode" valueReference="0" causality="parameter" variability="fixed" initial="exact"
      description="0 none, 1 segmentation fault, 2 abort, 3 exit(3), 4 hang (never returns)">
      <Integer start="0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="where" valueReference="1" causality="parameter" variability="fixed" initial="exact"
      description="0 fmi2DoStep, 1 fmi2ExitInitializationMode, 2 fmi2GetReal">
      <Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
