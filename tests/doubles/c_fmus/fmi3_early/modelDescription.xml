<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 CS test double (fmi3_early.c): sawtooth with events, returns early from doStep when allowed. -->
<fmiModelDescription fmiVersion="3.0" modelName="Fmi3Early" instantiationToken="{b2a4c6e8-0005-4000-8000-000000000005}"
  description="FMI 3.0 CS sawtooth with early return (C test double)" generationTool="hand-written (tests/doubles/c_fmus)">
  <CoSimulation modelIdentifier="fmi3_early" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    hasEventMode="false" mightReturnEarlyFromDoStep="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="3" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="y" valueReference="0" causality="output" variability="continuous" initial="calculated" unit="s" description="time since the last event"/>
    <Int32 name="n" valueReference="1" causality="output" variability="discrete" initial="exact" start="0" description="events so far"/>
    <Float64 name="period" valueReference="2" causality="parameter" variability="fixed" start="0.3" unit="s" description="time between events"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0" dependencies=""/>
    <Output valueReference="1" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
