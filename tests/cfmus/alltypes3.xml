<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="alltypes3"
  instantiationToken="{8c4e810f-3df3-4a00-8276-176fa3c9f003}"
  description="every FMI 3 scalar type, arrays and a Binary (hand-written C, tests)"
  generationTool="cyclo-cosim tests (hand-written)" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="alltypes3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false" canSerializeFMUState="false" hasEventMode="false"
    providesIntermediateUpdate="false"/>
  <TypeDefinitions>
    <EnumerationType name="Color">
      <Item name="red" value="1"/>
      <Item name="green" value="2"/>
      <Item name="blue" value="3"/>
    </EnumerationType>
  </TypeDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float32 name="f32_in" valueReference="1" causality="input" start="0.5"/>
    <Float32 name="f32_out" valueReference="2" causality="output"/>
    <Float64 name="f64_in" valueReference="3" causality="input" start="0.25"/>
    <Float64 name="f64_out" valueReference="4" causality="output"/>
    <Int8 name="i8_in" valueReference="5" causality="input" start="-3"/>
    <Int8 name="i8_out" valueReference="6" causality="output"/>
    <UInt8 name="u8_in" valueReference="7" causality="input" start="3"/>
    <UInt8 name="u8_out" valueReference="8" causality="output"/>
    <Int16 name="i16_in" valueReference="9" causality="input" start="-300"/>
    <Int16 name="i16_out" valueReference="10" causality="output"/>
    <UInt16 name="u16_in" valueReference="11" causality="input" start="300"/>
    <UInt16 name="u16_out" valueReference="12" causality="output"/>
    <Int32 name="i32_in" valueReference="13" causality="input" start="-70000"/>
    <Int32 name="i32_out" valueReference="14" causality="output"/>
    <UInt32 name="u32_in" valueReference="15" causality="input" start="70000"/>
    <UInt32 name="u32_out" valueReference="16" causality="output"/>
    <Int64 name="i64_in" valueReference="17" causality="input" start="-5000000000"/>
    <Int64 name="i64_out" valueReference="18" causality="output"/>
    <UInt64 name="u64_in" valueReference="19" causality="input" start="5000000000"/>
    <UInt64 name="u64_out" valueReference="20" causality="output"/>
    <Boolean name="bool_in" valueReference="21" causality="input" start="false"/>
    <Boolean name="bool_out" valueReference="22" causality="output"/>
    <String name="str_in" valueReference="23" causality="input"><Start value="a"/></String>
    <String name="str_out" valueReference="24" causality="output"/>
    <Enumeration name="enum_in" valueReference="25" declaredType="Color" causality="input" start="1"/>
    <Enumeration name="enum_out" valueReference="26" declaredType="Color" causality="output"/>
    <UInt64 name="n" valueReference="27" causality="structuralParameter" variability="fixed" start="3"/>
    <Float64 name="vec_in" valueReference="28" causality="input" start="0 0 0">
      <Dimension valueReference="27"/>
    </Float64>
    <Float64 name="vec_out" valueReference="29" causality="output">
      <Dimension valueReference="27"/>
    </Float64>
    <Float64 name="mat_out" valueReference="30" causality="output">
      <Dimension start="2"/>
      <Dimension start="3"/>
    </Float64>
    <Binary name="blob_out" valueReference="31" causality="output"/>
    <Float64 name="gain" valueReference="32" causality="parameter" variability="fixed" start="1"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2" dependencies="1"/>
    <Output valueReference="4" dependencies="3"/>
    <Output valueReference="6" dependencies="5"/>
    <Output valueReference="8" dependencies="7"/>
    <Output valueReference="10" dependencies="9"/>
    <Output valueReference="12" dependencies="11"/>
    <Output valueReference="14" dependencies="13"/>
    <Output valueReference="16" dependencies="15"/>
    <Output valueReference="18" dependencies="17"/>
    <Output valueReference="20" dependencies="19"/>
    <Output valueReference="22" dependencies="21"/>
    <Output valueReference="24" dependencies="23"/>
    <Output valueReference="26" dependencies="25"/>
    <Output valueReference="29" dependencies="28"/>
    <Output valueReference="30" dependencies=""/>
    <Output valueReference="31" dependencies=""/>
    <InitialUnknown valueReference="2" dependencies="1"/>
    <InitialUnknown valueReference="4" dependencies="3"/>
    <InitialUnknown valueReference="6" dependencies="5"/>
    <InitialUnknown valueReference="8" dependencies="7"/>
    <InitialUnknown valueReference="10" dependencies="9"/>
    <InitialUnknown valueReference="12" dependencies="11"/>
    <InitialUnknown valueReference="14" dependencies="13"/>
    <InitialUnknown valueReference="16" dependencies="15"/>
    <InitialUnknown valueReference="18" dependencies="17"/>
    <InitialUnknown valueReference="20" dependencies="19"/>
    <InitialUnknown valueReference="22" dependencies="21"/>
    <InitialUnknown valueReference="24" dependencies="23"/>
    <InitialUnknown valueReference="26" dependencies="25"/>
    <InitialUnknown valueReference="29" dependencies="28"/>
    <InitialUnknown valueReference="30" dependencies=""/>
    <InitialUnknown valueReference="31" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
