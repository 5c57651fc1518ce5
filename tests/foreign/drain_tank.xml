<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="drain_tank"
  guid="{5c0f3d2e-7a41-4d8e-9b6a-2f1e0c9d8a71}"
  description="Tank filled by a pump and drained through a valve (hand-written C, cogmech tests)"
  generationTool="hand-written"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="drain_tank"
    canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="@ONLY_ONCE@"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="m3/s"><BaseUnit m="3" s="-1"/></Unit>
    <Unit name="m2/s"><BaseUnit m="2" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.05"/>
  <ModelVariables>
    <ScalarVariable name="inflow" valueReference="0" causality="input" variability="continuous" description="pump flow rate while the pump is on">
      <Real unit="m3/s" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="level" valueReference="1" causality="output" variability="continuous" initial="calculated" description="water level">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="outflow" valueReference="2" causality="output" variability="continuous" initial="calculated" description="flow through the valve">
      <Real unit="m3/s"/>
    </ScalarVariable>
    <ScalarVariable name="area" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="tank cross-section">
      <Real unit="m2" start="0.5"/>
    </ScalarVariable>
    <ScalarVariable name="valve_coefficient" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="valve conductance per setting">
      <Real unit="m2/s" start="0.1"/>
    </ScalarVariable>
    <ScalarVariable name="initial_level" valueReference="5" causality="parameter" variability="fixed" initial="exact" description="level at the start">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="overflow_level" valueReference="6" causality="parameter" variability="fixed" initial="exact" description="level above which the tank overflows">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="fail_time" valueReference="7" causality="input" variability="continuous" description="a step ending after this time fails (negative: never)">
      <Real unit="s" start="-1"/>
    </ScalarVariable>
    <ScalarVariable name="nan_time" valueReference="8" causality="input" variability="continuous" description="from this time on the level is NaN (negative: never)">
      <Real unit="s" start="-1"/>
    </ScalarVariable>
    <ScalarVariable name="valve_setting" valueReference="0" causality="input" variability="discrete" description="valve opening: 0 (closed) to 3">
      <Integer start="1" min="0" max="3"/>
    </ScalarVariable>
    <ScalarVariable name="steps_taken" valueReference="1" causality="output" variability="discrete" initial="calculated" description="communication steps done">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="pump_on" valueReference="0" causality="input" variability="discrete" description="pump switched on">
      <Boolean start="true"/>
    </ScalarVariable>
    <ScalarVariable name="overflowing" valueReference="1" causality="output" variability="discrete" initial="calculated" description="level above overflow_level">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="fault_kind" valueReference="2" causality="input" variability="discrete" description="how a step after fail_time fails: 0 Error, 1 segfault, 2 abort, 3 hang, 4 Discard, 5 Fatal, 6 a flood of log messages, then Error">
      <Integer start="0" min="0" max="6"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="11"/>
      <Unknown index="13"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="11"/>
      <Unknown index="13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
