<?xml version="1.0" encoding="UTF-8"?>
<!-- The FMI 3.0 crash double's Model Exchange build for the isolation tests (the C source is
     ../isocrash3/isocrash3.c, shared with the co-simulation build). fault (Int32 parameter)
     picks how it dies, where in which call, fail_time when. -->
<fmiModelDescription fmiVersion="3.0" modelName="isocrash3" instantiationToken="{a47c2e19-8d05-4b3f-9e61-7c2d5f0b8a93}"
  description="FMI 3.0 ME crash injection: segfault, abort, exit, endless loop in GetContinuousStateDerivatives, initialisation or GetFloat64"
  generationTool="hand-written (Newt tests/doubles/crash_fmus)">
  <ModelExchange modelIdentifier="isocrash3" canGetAndSetFMUState="true" canSerializeFMUState="true"
    needsCompletedIntegratorStep="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="1"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="5" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="u" valueReference="0" causality="input" variability="continuous" start="0.0" unit="m" description="input, added to y"/>
    <Float64 name="y" valueReference="1" causality="output" variability="continuous" initial="calculated" unit="m" description="x + u"/>
    <Float64 name="fail_time" valueReference="2" causality="parameter" variability="fixed" start="1e300" unit="s" description="derivative and GetFloat64 faults strike once the time is past this"/>
    <Int32 name="fault" valueReference="3" causality="parameter" variability="fixed" start="0" description="0 none, 1 segmentation fault, 2 abort(), 3 exit(3), 4 endless loop"/>
    <Int32 name="where" valueReference="4" causality="parameter" variability="fixed" start="3" description="1 fmi3ExitInitializationMode, 2 fmi3GetFloat64, 3 fmi3GetContinuousStateDerivatives"/>
    <Float64 name="x" valueReference="6" causality="local" variability="continuous" initial="calculated" unit="s" description="the FMU's time as a state (x' = 1), the start time initially"/>
    <Float64 name="der(x)" valueReference="7" causality="local" variability="continuous" initial="calculated" unit="1" derivative="6" description="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="0 6"/>
    <ContinuousStateDerivative valueReference="7" dependencies=""/>
    <InitialUnknown valueReference="1" dependencies="0"/>
    <InitialUnknown valueReference="6" dependencies=""/>
    <InitialUnknown valueReference="7" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
