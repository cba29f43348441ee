<?xml version="1.0" encoding="UTF-8"?>
<!-- Crashing FMI 3.0 test FMU of the isolation tests (isocrash3.c, the twin of ../isocrash).
     fault (Int32 parameter) picks how it dies, where in which call, fail_time when. -->
<fmiModelDescription fmiVersion="3.0" modelName="isocrash3" instantiationToken="{5c1e9a27-6d3b-4f80-b2a9-3e7d0c4f8b15}"
  description="FMI 3.0 CS crash injection: segfault, abort, exit, endless loop in doStep, initialisation or GetFloat64"
  generationTool="hand-written (Newt tests/doubles/crash_fmus)">
  <CoSimulation modelIdentifier="isocrash3" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    canSerializeFMUState="true" hasEventMode="false" mightReturnEarlyFromDoStep="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="5" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="u" valueReference="0" causality="input" variability="continuous" start="0.0" unit="m" description="input, added to y"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous" initial="calculated" unit="m" description="time at the end of the last step + u"/>
    <Float64 name="fail_time" valueReference="2" causality="parameter" variability="fixed" start="1e300" unit="s" description="doStep and GetFloat64 faults strike in the first step ending after this time"/>
    <Int32 name="fault" valueReference="3" causality="parameter" variability="fixed" start="0" description="0 none, 1 segmentation fault, 2 abort(), 3 exit(3), 4 endless loop"/>
    <Int32 name="where" valueReference="4" causality="parameter" variability="fixed" start="0" description="0 fmi3DoStep, 1 fmi3ExitInitializationMode, 2 fmi3GetFloat64"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <InitialUnknown valueReference="1" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
