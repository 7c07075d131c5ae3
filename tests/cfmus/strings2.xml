<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="strings2"
  guid="{1f6f2a55-7f53-4c59-9c0e-5b0d6c2e0a02}"
  description="FMI 2 String and Enumeration variables (hand-written C, tests)"
  generationTool="cyclo-cosim tests (hand-written)" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="strings2" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <SimpleType name="Level">
      <Enumeration>
        <Item name="low" value="1"/>
        <Item name="mid" value="2"/>
        <Item name="high" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="label" valueReference="1" causality="input" variability="discrete">
      <String start="start"/></ScalarVariable>
    <ScalarVariable name="label_out" valueReference="2" causality="output" variability="discrete">
      <String/></ScalarVariable>
    <ScalarVariable name="level" valueReference="3" causality="input" variability="discrete">
      <Enumeration declaredType="Level" start="1"/></ScalarVariable>
    <ScalarVariable name="level_out" valueReference="4" causality="output" variability="discrete">
      <Enumeration declaredType="Level"/></ScalarVariable>
    <ScalarVariable name="x_in" valueReference="5" causality="input" variability="continuous">
      <Real start="0"/></ScalarVariable>
    <ScalarVariable name="x_out" valueReference="6" causality="output" variability="continuous">
      <Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="4" dependencies="3"/>
      <Unknown index="6" dependencies="5"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="4" dependencies="3"/>
      <Unknown index="6" dependencies="5"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
