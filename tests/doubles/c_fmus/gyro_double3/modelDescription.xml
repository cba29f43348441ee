<?xml version="1.0" encoding="UTF-8"?>
<!-- FMI 3.0 CS GyroStabilizer test double (gyro_double3.c, the model of ../gyro_double on the FMI 3.0 layer):
     a Simulink-like FMI 3.0 co-simulation export without event mode: fixed 5 ms step, no state get/set. -->
<fmiModelDescription fmiVersion="3.0" modelName="GyroStabilizer" instantiationToken="{6f0c1e2a-3b4d-4e5f-8a9b-0c1d2e3f4a53}"
  description="C test double of the gyro slot (behaves like a Simulink FMI 3.0 CS export)"
  generationTool="hand-written (Newt tests/doubles/c_fmus)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="GyroStabilizer3" canHandleVariableCommunicationStepSize="false" canGetAndSetFMUState="false"
    canSerializeFMUState="false" hasEventMode="false" mightReturnEarlyFromDoStep="false"/>
  <UnitDefinitions>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="N.m.s"><BaseUnit kg="1" m="2" s="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.005"/>
  <ModelVariables>
    <Float64 name="time" valueReference="45" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="v" valueReference="0" causality="input" variability="continuous" unit="m/s" start="0.0" description="vehicle forward speed"/>
    <Float64 name="a" valueReference="1" causality="input" variability="continuous" unit="m/s2" start="0.0" description="longitudinal acceleration"/>
    <Float64 name="y_v" valueReference="2" causality="input" variability="continuous" unit="m" start="0.0" description="front sprung displacement, up"/>
    <Float64 name="z_v" valueReference="3" causality="input" variability="continuous" unit="m/s" start="0.0" description="front sprung velocity, up"/>
    <Float64 name="M_dist" valueReference="4" causality="input" variability="continuous" unit="N.m" start="0.0" description="disturbance roll moment about +x"/>
    <Float64 name="F_lat" valueReference="5" causality="input" variability="continuous" unit="N" start="0.0" description="lateral disturbance force at CoG height, +y"/>
    <Boolean name="enable" valueReference="43" causality="input" variability="discrete" start="true" description="balancing controller on"/>
    <Float64 name="phi" valueReference="10" causality="output" variability="continuous" initial="calculated" unit="rad" description="roll angle, + = leaning right"/>
    <Float64 name="phi_dot" valueReference="11" causality="output" variability="continuous" initial="calculated" unit="rad/s" description="roll rate"/>
    <Float64 name="delta" valueReference="12" causality="output" variability="continuous" initial="calculated" unit="rad" description="gimbal angle"/>
    <Float64 name="delta_dot" valueReference="13" causality="output" variability="continuous" initial="calculated" unit="rad/s" description="gimbal rate"/>
    <Float64 name="M_roll" valueReference="14" causality="output" variability="continuous" initial="calculated" unit="N.m" description="precession moment on the body about +x"/>
    <Float64 name="T_gimbal" valueReference="15" causality="output" variability="continuous" initial="calculated" unit="N.m" description="gimbal motor torque"/>
    <Float64 name="M_pitch" valueReference="16" causality="output" variability="continuous" initial="calculated" unit="N.m" description="gyro reaction on the body about +y"/>
    <Float64 name="M_yaw" valueReference="17" causality="output" variability="continuous" initial="calculated" unit="N.m" description="gyro reaction on the body about +z"/>
    <Float64 name="dN_f_gyro" valueReference="18" causality="output" variability="continuous" initial="calculated" unit="N" description="front load change M_pitch/b"/>
    <Int32 name="mode" valueReference="44" causality="output" variability="discrete" initial="calculated" description="0 = disabled, 1 = balancing"/>
    <Float64 name="m" valueReference="30" causality="parameter" variability="fixed" unit="kg" start="316.5"/>
    <Float64 name="g" valueReference="31" causality="parameter" variability="fixed" unit="m/s2" start="9.81"/>
    <Float64 name="h_g" valueReference="32" causality="parameter" variability="fixed" unit="m" start="0.56"/>
    <Float64 name="b" valueReference="33" causality="parameter" variability="fixed" unit="m" start="2.5"/>
    <Float64 name="x_g" valueReference="34" causality="parameter" variability="fixed" unit="m" start="1.409"/>
    <Float64 name="I_x" valueReference="35" causality="parameter" variability="fixed" unit="kg.m2" start="163.34565"/>
    <Float64 name="H" valueReference="36" causality="parameter" variability="fixed" unit="N.m.s" start="188.49556"/>
    <Float64 name="I_g" valueReference="37" causality="parameter" variability="fixed" unit="kg.m2" start="0.25"/>
    <Float64 name="omega_srv" valueReference="38" causality="parameter" variability="fixed" unit="rad/s" start="50.0"/>
    <Float64 name="K_p" valueReference="39" causality="parameter" variability="tunable" unit="N.m" start="4809.6226"/>
    <Float64 name="K_d" valueReference="40" causality="parameter" variability="tunable" unit="N.m.s" start="1119.1734"/>
    <Float64 name="K_c" valueReference="41" causality="parameter" variability="tunable" unit="1/s" start="0.75156547"/>
    <Float64 name="phi0" valueReference="42" causality="parameter" variability="fixed" unit="rad" start="0.0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="10"/>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <Output valueReference="13"/>
    <Output valueReference="14"/>
    <Output valueReference="15"/>
    <Output valueReference="16"/>
    <Output valueReference="17"/>
    <Output valueReference="18"/>
    <Output valueReference="44"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="14"/>
    <InitialUnknown valueReference="15"/>
    <InitialUnknown valueReference="16"/>
    <InitialUnknown valueReference="17"/>
    <InitialUnknown valueReference="18"/>
    <InitialUnknown valueReference="44"/>
  </ModelStructure>
</fmiModelDescription>
