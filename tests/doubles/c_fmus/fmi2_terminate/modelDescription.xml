<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 2.0 CS test double (fmi2_terminate.c): y = a t, ends the simulation at t_end (fmi2Discard + fmi2Terminated). -->
<fmiModelDescription fmiVersion="2.0" modelName="Fmi2Terminate" guid="{b2a4c6e8-0006-4000-8000-000000000006}"
  description="FMI 2.0 CS ramp that ends the simulation (C test double)" generationTool="hand-written (tests/doubles/c_fmus)"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="fmi2_terminate" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"
    canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="calculated" description="a t">
      <Real unit="m"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="a" valueReference="1" causality="parameter" variability="fixed" description="slope">
      <Real unit="m/s" start="2"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="t_end" valueReference="2" causality="parameter" variability="fixed" description="time of the final event">
      <Real unit="s" start="0.5"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1"/></Outputs>
    <InitialUnknowns><Unknown index="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
