<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 CS test double (fmi3_gain.c): y = k u (direct feedthrough), x = integral of u. -->
<fmiModelDescription fmiVersion="3.0" modelName="Fmi3Gain" instantiationToken="{b2a4c6e8-0001-4000-8000-000000000001}"
  description="FMI 3.0 CS gain and integrator (C test double)" generationTool="hand-written (tests/doubles/c_fmus)">
  <CoSimulation modelIdentifier="fmi3_gain" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    canSerializeFMUState="false" hasEventMode="false" mightReturnEarlyFromDoStep="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m.s"><BaseUnit m="1" s="1"/></Unit>
    <Unit name="1"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="4" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="u" valueReference="0" causality="input" variability="continuous" start="0" unit="m" description="input"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="2" unit="1" description="gain"/>
    <Float64 name="y" valueReference="2" causality="output" variability="continuous" unit="m" description="k u"/>
    <Float64 name="x" valueReference="3" causality="output" variability="continuous" initial="exact" start="0" unit="m.s" description="integral of u"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="0"/>
    <Output valueReference="3" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="0"/>
  </ModelStructure>
</fmiModelDescription>
