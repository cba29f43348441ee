<?xml version="1.0" encoding="UTF-8"?>
<!-- The crash double's co-simulation build for the isolation tests (isocrash.c).
     fault (Integer parameter) picks how it dies, where in which call, fail_time when. -->
<fmiModelDescription fmiVersion="2.0" modelName="isocrash" guid="{8a2f4c61-3b7e-4d90-a1c5-6e0b9d2f7a34}"
  description="FMI 2.0 CS crash injection: segfault, abort, exit, hang in doStep, initialisation or GetReal"
  generationTool="hand-written (Newt tests/doubles/crash_fmus)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="isocrash" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.1"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="u" valueReference="0" causality="input" variability="continuous" description="input, added to y">
      <Real unit="m" start="0.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="y" valueReference="1" causality="output" variability="continuous" initial="calculated" description="time at the end of the last step + u">
      <Real unit="m"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="fail_time" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="doStep and GetReal faults strike in the first step ending after this time">
      <Real unit="s" start="1e300"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="fault" valueReference="0" causality="parameter" variability="fixed" initial="exact"
      description="0 none, 1 segmentation fault, 2 abort(), 3 exit(3), 4 hang (never returns)">
      <Integer start="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="where" valueReference="1" causality="parameter" variability="fixed" initial="exact"
      description="0 fmi2DoStep, 1 fmi2ExitInitializationMode, 2 fmi2GetReal">
      <Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
