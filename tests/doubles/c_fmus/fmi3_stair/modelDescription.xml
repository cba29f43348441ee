<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 CS test double (fmi3_stair.c): time-event stair y = height * floor(t / period). -->
<fmiModelDescription fmiVersion="3.0" modelName="Fmi3Stair" instantiationToken="{b2a4c6e8-0002-4000-8000-000000000002}"
  description="FMI 3.0 CS time-event stair (C test double)" generationTool="hand-written (tests/doubles/c_fmus)">
  <CoSimulation modelIdentifier="fmi3_stair" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    hasEventMode="false" mightReturnEarlyFromDoStep="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="4" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="y" valueReference="0" causality="output" variability="discrete" initial="calculated" unit="m" description="height n"/>
    <Int32 name="n" valueReference="1" causality="output" variability="discrete" initial="exact" start="0" description="events so far"/>
    <Float64 name="period" valueReference="2" causality="parameter" variability="fixed" start="0.25" unit="s" description="time between events"/>
    <Float64 name="height" valueReference="3" causality="parameter" variability="fixed" start="1.5" unit="m" description="step height"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0" dependencies=""/>
    <Output valueReference="1" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
