<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="pump_station"
  instantiationToken="{8e2b6c1a-3f47-4d0e-a5b9-71c2d4e6f830}"
  description="Three pumps in parallel with first-order spin-up (hand-written C, FMI 3.0, cogmech tests)"
  generationTool="hand-written"
  variableNamingConvention="structured">
  <CoSimulation
    modelIdentifier="pump_station"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m3/s"><BaseUnit m="3" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="PumpMode">
      <Item name="eco" value="1" description="driven pumps run at eco_factor times their nominal flow"/>
      <Item name="boost" value="2" description="driven pumps run at their nominal flow"/>
    </EnumerationType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Int32 name="pumps_running" valueReference="1" causality="input" variability="discrete" start="0" min="0" max="3" description="pumps switched on, the first ones first"/>
    <Enumeration name="mode" valueReference="2" declaredType="PumpMode" causality="input" variability="discrete" start="2" description="operating mode"/>
    <Boolean name="emergency_stop" valueReference="3" causality="input" variability="discrete" start="false" description="stops every pump"/>
    <Float64 name="suction_level" valueReference="4" causality="input" variability="continuous" start="1" unit="m" description="water level at the suction side"/>
    <Float64 name="fail_time" valueReference="5" causality="input" variability="continuous" start="-1" unit="s" description="a step ending after this time fails (negative: never)"/>
    <Float64 name="nominal_flow" valueReference="6" causality="parameter" variability="fixed" start="0.01 0.02 0.04" unit="m3/s" description="flow of each pump at full speed">
      <Dimension start="3"/>
    </Float64>
    <Float32 name="time_constant" valueReference="7" causality="parameter" variability="fixed" start="0.5" unit="s" description="spin-up and run-down time constant"/>
    <Float64 name="eco_factor" valueReference="8" causality="parameter" variability="fixed" start="0.5" description="fraction of the nominal flow in eco mode"/>
    <Float64 name="min_suction_level" valueReference="9" causality="parameter" variability="fixed" start="0.2" unit="m" description="lowest safe suction level"/>
    <Float64 name="flow" valueReference="10" causality="output" variability="continuous" unit="m3/s" description="flow of each pump">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="total_flow" valueReference="11" causality="output" variability="continuous" unit="m3/s" description="flow of the station"/>
    <UInt8 name="pumps_on" valueReference="12" causality="output" variability="discrete" description="pumps driven (0 under an emergency stop)"/>
    <UInt64 name="steps_taken" valueReference="13" causality="output" variability="discrete" description="communication steps done"/>
    <Float64 name="suction_margin" valueReference="14" causality="output" variability="continuous" unit="m" description="suction_level - min_suction_level"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="10"/>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <Output valueReference="13"/>
    <Output valueReference="14"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="14"/>
  </ModelStructure>
</fmiModelDescription>
