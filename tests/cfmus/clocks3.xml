<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="clocks3"
  instantiationToken="{5b0f3c1e-8a7d-4e42-9c11-2d6a0f3b7c01}"
  description="FMI 3 Co-Simulation with Event Mode and clocks (hand-written C, tests)"
  generationTool="cyclo-cosim tests (hand-written)">
  <CoSimulation modelIdentifier="clocks3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false" canSerializeFMUState="false" hasEventMode="true"
    providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>
  <DefaultExperiment startTime="0" stopTime="2"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Clock name="tick" valueReference="1" causality="input" intervalVariability="constant"
      intervalDecimal="0.25" shiftDecimal="0.1" description="periodic input clock"/>
    <Int32 name="ticks" valueReference="2" causality="output" variability="discrete"
      clocks="1" initial="exact" start="0" description="number of tick activations"/>
    <Clock name="echo" valueReference="3" causality="input" intervalVariability="countdown"
      description="countdown clock: the FMU schedules it delay s after every tick"/>
    <Float64 name="echo_time" valueReference="4" causality="output" variability="discrete"
      clocks="3" initial="exact" start="-1" description="time of the last echo activation"/>
    <Float64 name="delay" valueReference="5" causality="parameter" variability="fixed"
      start="0.1"/>
    <Float64 name="x" valueReference="6" causality="output" variability="continuous"
      initial="exact" start="0" description="x = time - start (not clocked)"/>
    <Clock name="alarm" valueReference="7" causality="output" intervalVariability="triggered"
      description="output clock: ticks with every 4th tick"/>
    <Int32 name="alarms" valueReference="8" causality="output" variability="discrete"
      clocks="7" initial="exact" start="0" description="number of alarm ticks"/>
    <Float64 name="flag_at" valueReference="9" causality="parameter" variability="fixed"
      start="0.6" description="time of the FMU's own time event"/>
    <Boolean name="flag" valueReference="10" causality="output" variability="discrete"
      initial="exact" start="false" description="true from the time event at flag_at on (not clocked)"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
    <Output valueReference="4"/>
    <Output valueReference="6"/>
    <Output valueReference="7"/>
    <Output valueReference="8"/>
    <Output valueReference="10"/>
    <InitialUnknown valueReference="7"/>
  </ModelStructure>
</fmiModelDescription>
