<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 CS test double (fmi3_terminate.c): y = a t, ends the simulation at t_end (terminateSimulation). -->
<fmiModelDescription fmiVersion="3.0" modelName="Fmi3Terminate" instantiationToken="{b2a4c6e8-0004-4000-8000-000000000004}"
  description="FMI 3.0 CS ramp that ends the simulation (C test double)" generationTool="hand-written (tests/doubles/c_fmus)">
  <CoSimulation modelIdentifier="fmi3_terminate" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    hasEventMode="false" mightReturnEarlyFromDoStep="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="3" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="y" valueReference="0" causality="output" variability="continuous" initial="calculated" unit="m" description="a t"/>
    <Float64 name="a" valueReference="1" causality="parameter" variability="fixed" start="2" unit="m/s" description="slope"/>
    <Float64 name="t_end" valueReference="2" causality="parameter" variability="fixed" start="0.5" unit="s" description="time of the final event"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
