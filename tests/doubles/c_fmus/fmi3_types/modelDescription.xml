<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 CS test double (fmi3_types.c): every scalar type, one input and one output each. -->
<fmiModelDescription fmiVersion="3.0" modelName="Fmi3Types" instantiationToken="{b2a4c6e8-0003-4000-8000-000000000003}"
  description="FMI 3.0 CS all scalar types (C test double)" generationTool="hand-written (tests/doubles/c_fmus)">
  <CoSimulation modelIdentifier="fmi3_types" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"
    hasEventMode="false" mightReturnEarlyFromDoStep="false"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="26" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float32 name="u_f32" valueReference="0" causality="input" variability="continuous" start="0.5" unit="m" description="Float32 input"/>
    <Float64 name="u_f64" valueReference="1" causality="input" variability="continuous" start="1.25" unit="m" description="Float64 input"/>
    <Int8 name="u_i8" valueReference="2" causality="input" variability="discrete" start="-3" description="Int8 input"/>
    <UInt8 name="u_u8" valueReference="3" causality="input" variability="discrete" start="200" description="UInt8 input"/>
    <Int16 name="u_i16" valueReference="4" causality="input" variability="discrete" start="-300" description="Int16 input"/>
    <UInt16 name="u_u16" valueReference="5" causality="input" variability="discrete" start="60000" description="UInt16 input"/>
    <Int32 name="u_i32" valueReference="6" causality="input" variability="discrete" start="-70000" description="Int32 input"/>
    <UInt32 name="u_u32" valueReference="7" causality="input" variability="discrete" start="3000000" description="UInt32 input"/>
    <Int64 name="u_i64" valueReference="8" causality="input" variability="discrete" start="-5" description="Int64 input"/>
    <UInt64 name="u_u64" valueReference="9" causality="input" variability="discrete" start="7" description="UInt64 input"/>
    <Boolean name="u_bool" valueReference="10" causality="input" variability="discrete" start="true" description="Boolean input"/>
    <Float32 name="y_f32" valueReference="11" causality="output" variability="continuous" unit="m" description="Float32 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <Float64 name="y_f64" valueReference="12" causality="output" variability="continuous" unit="m" description="Float64 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <Int8 name="y_i8" valueReference="13" causality="output" variability="discrete" description="Int8 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <UInt8 name="y_u8" valueReference="14" causality="output" variability="discrete" description="UInt8 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <Int16 name="y_i16" valueReference="15" causality="output" variability="discrete" description="Int16 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <UInt16 name="y_u16" valueReference="16" causality="output" variability="discrete" description="UInt16 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <Int32 name="y_i32" valueReference="17" causality="output" variability="discrete" description="Int32 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <UInt32 name="y_u32" valueReference="18" causality="output" variability="discrete" description="UInt32 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <Int64 name="y_i64" valueReference="19" causality="output" variability="discrete" description="Int64 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <UInt64 name="y_u64" valueReference="20" causality="output" variability="discrete" description="UInt64 output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <Boolean name="y_bool" valueReference="21" causality="output" variability="discrete" description="Boolean output: u + 1 (Float32: 2 u, Boolean: not u)"/>
    <String name="label" valueReference="22" causality="parameter" variability="fixed" description="a text"><Start value="newt"/></String>
    <Binary name="blob" valueReference="23" causality="parameter" variability="fixed" description="some bytes"><Start value="0102fa"/></Binary>
    <Int32 name="n_label" valueReference="24" causality="output" variability="discrete" description="length of label"/>
    <UInt64 name="blob_sum" valueReference="25" causality="output" variability="discrete" description="sum of the bytes of blob"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="11" dependencies="0"/>
    <Output valueReference="12" dependencies="1"/>
    <Output valueReference="13" dependencies="2"/>
    <Output valueReference="14" dependencies="3"/>
    <Output valueReference="15" dependencies="4"/>
    <Output valueReference="16" dependencies="5"/>
    <Output valueReference="17" dependencies="6"/>
    <Output valueReference="18" dependencies="7"/>
    <Output valueReference="19" dependencies="8"/>
    <Output valueReference="20" dependencies="9"/>
    <Output valueReference="21" dependencies="10"/>
    <Output valueReference="24" dependencies=""/>
    <Output valueReference="25" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
