<?xml version="1.0" encoding="UTF-8"?>

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-150.00,-150.00,150.00,150.00" origBoundary="-150.00,-150.00,150.00,150.00" projParameter="!"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="6.51" length="9.03" shape="-8.00,13.60 -8.35,11.15 -9.40,9.40 -11.15,8.35 -13.60,8.00"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" speed="13.42" length="27.20" shape="-8.00,13.60 -8.00,-13.60"/>
        <lane id=":C_1_1" index="1" speed="13.42" length="27.20" shape="-4.80,13.60 -4.80,-13.60"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" speed="10.36" length="12.07" shape="-1.60,13.60 -0.65,6.95 2.10,2.36"/>
    </edge>
    <edge id=":C_16" function="internal">
        <lane id=":C_16_0" index="0" speed="10.36" length="12.44" shape="2.10,2.36 2.20,2.20 6.95,-0.65 13.60,-1.60"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" speed="6.51" length="9.03" shape="13.60,8.00 11.15,8.35 9.40,9.40 8.35,11.15 8.00,13.60"/>
    </edge>
    <edge id=":C_5" function="internal">
        <lane id=":C_5_0" index="0" speed="13.42" length="27.20" shape="13.60,8.00 -13.60,8.00"/>
        <lane id=":C_5_1" index="1" speed="13.42" length="27.20" shape="13.60,4.80 -13.60,4.80"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" speed="10.36" length="12.07" shape="13.60,1.60 6.95,0.65 2.36,-2.10"/>
    </edge>
    <edge id=":C_17" function="internal">
        <lane id=":C_17_0" index="0" speed="10.36" length="12.44" shape="2.36,-2.10 2.20,-2.20 -0.65,-6.95 -1.60,-13.60"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" speed="6.51" length="9.03" shape="8.00,-13.60 8.35,-11.15 9.40,-9.40 11.15,-8.35 13.60,-8.00"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" speed="13.42" length="27.20" shape="8.00,-13.60 8.00,13.60"/>
        <lane id=":C_9_1" index="1" speed="13.42" length="27.20" shape="4.80,-13.60 4.80,13.60"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" speed="10.36" length="12.07" shape="1.60,-13.60 0.65,-6.95 -2.10,-2.36"/>
    </edge>
    <edge id=":C_18" function="internal">
        <lane id=":C_18_0" index="0" speed="10.36" length="12.44" shape="-2.10,-2.36 -2.20,-2.20 -6.95,0.65 -13.60,1.60"/>
    </edge>
    <edge id=":C_12" function="internal">
        <lane id=":C_12_0" index="0" speed="6.51" length="9.03" shape="-13.60,-8.00 -11.15,-8.35 -9.40,-9.40 -8.35,-11.15 -8.00,-13.60"/>
    </edge>
    <edge id=":C_13" function="internal">
        <lane id=":C_13_0" index="0" speed="13.42" length="27.20" shape="-13.60,-8.00 13.60,-8.00"/>
        <lane id=":C_13_1" index="1" speed="13.42" length="27.20" shape="-13.60,-4.80 13.60,-4.80"/>
    </edge>
    <edge id=":C_15" function="internal">
        <lane id=":C_15_0" index="0" speed="10.36" length="12.07" shape="-13.60,-1.60 -6.95,-0.65 -2.36,2.10"/>
    </edge>
    <edge id=":C_19" function="internal">
        <lane id=":C_19_0" index="0" speed="10.36" length="12.44" shape="-2.36,2.10 -2.20,2.20 0.65,6.95 1.60,13.60"/>
    </edge>

    <edge id="C-E" from="C" to="E" priority="-1" length="150.00">
        <lane id="C-E_0" index="0" speed="13.42" length="150.00" shape="13.60,-8.00 150.00,-8.00"/>
        <lane id="C-E_1" index="1" speed="13.42" length="150.00" shape="13.60,-4.80 150.00,-4.80"/>
        <lane id="C-E_2" index="2" speed="13.42" length="150.00" shape="13.60,-1.60 150.00,-1.60"/>
    </edge>
    <edge id="C-N" from="C" to="N" priority="-1" length="150.00">
        <lane id="C-N_0" index="0" speed="13.42" length="150.00" shape="8.00,13.60 8.00,150.00"/>
        <lane id="C-N_1" index="1" speed="13.42" length="150.00" shape="4.80,13.60 4.80,150.00"/>
        <lane id="C-N_2" index="2" speed="13.42" length="150.00" shape="1.60,13.60 1.60,150.00"/>
    </edge>
    <edge id="C-S" from="C" to="S" priority="-1" length="150.00">
        <lane id="C-S_0" index="0" speed="13.42" length="150.00" shape="-8.00,-13.60 -8.00,-150.00"/>
        <lane id="C-S_1" index="1" speed="13.42" length="150.00" shape="-4.80,-13.60 -4.80,-150.00"/>
        <lane id="C-S_2" index="2" speed="13.42" length="150.00" shape="-1.60,-13.60 -1.60,-150.00"/>
    </edge>
    <edge id="C-W" from="C" to="W" priority="-1" length="150.00">
        <lane id="C-W_0" index="0" speed="13.42" length="150.00" shape="-13.60,8.00 -150.00,8.00"/>
        <lane id="C-W_1" index="1" speed="13.42" length="150.00" shape="-13.60,4.80 -150.00,4.80"/>
        <lane id="C-W_2" index="2" speed="13.42" length="150.00" shape="-13.60,1.60 -150.00,1.60"/>
    </edge>
    <edge id="E-C" from="E" to="C" priority="-1" length="150.00">
        <lane id="E-C_0" index="0" speed="13.42" length="150.00" shape="150.00,8.00 13.60,8.00"/>
        <lane id="E-C_1" index="1" speed="13.42" length="150.00" shape="150.00,4.80 13.60,4.80"/>
        <lane id="E-C_2" index="2" speed="13.42" length="150.00" shape="150.00,1.60 13.60,1.60"/>
    </edge>
    <edge id="N-C" from="N" to="C" priority="-1" length="150.00">
        <lane id="N-C_0" index="0" speed="13.42" length="150.00" shape="-8.00,150.00 -8.00,13.60"/>
        <lane id="N-C_1" index="1" speed="13.42" length="150.00" shape="-4.80,150.00 -4.80,13.60"/>
        <lane id="N-C_2" index="2" speed="13.42" length="150.00" shape="-1.60,150.00 -1.60,13.60"/>
    </edge>
    <edge id="S-C" from="S" to="C" priority="-1" length="150.00">
        <lane id="S-C_0" index="0" speed="13.42" length="150.00" shape="8.00,-150.00 8.00,-13.60"/>
        <lane id="S-C_1" index="1" speed="13.42" length="150.00" shape="4.80,-150.00 4.80,-13.60"/>
        <lane id="S-C_2" index="2" speed="13.42" length="150.00" shape="1.60,-150.00 1.60,-13.60"/>
    </edge>
    <edge id="W-C" from="W" to="C" priority="-1" length="150.00">
        <lane id="W-C_0" index="0" speed="13.42" length="150.00" shape="-150.00,-8.00 -13.60,-8.00"/>
        <lane id="W-C_1" index="1" speed="13.42" length="150.00" shape="-150.00,-4.80 -13.60,-4.80"/>
        <lane id="W-C_2" index="2" speed="13.42" length="150.00" shape="-150.00,-1.60 -13.60,-1.60"/>
    </edge>

    <tlLogic id="C" type="static" programID="0" offset="0">
        <phase duration="33" state="GGGgrrrrGGGgrrrr"/>
        <phase duration="3"  state="yyygrrrryyygrrrr"/>
        <phase duration="6"  state="rrrGrrrrrrrGrrrr"/>
        <phase duration="3"  state="rrryrrrrrrryrrrr"/>
        <phase duration="33" state="rrrrGGGgrrrrGGGg"/>
        <phase duration="3"  state="rrrryyygrrrryyyg"/>
        <phase duration="6"  state="rrrrrrrGrrrrrrrG"/>
        <phase duration="3"  state="rrrrrrryrrrrrrry"/>
    </tlLogic>

    <junction id="C" type="traffic_light" x="0.00" y="0.00" incLanes="N-C_0 N-C_1 N-C_2 E-C_0 E-C_1 E-C_2 S-C_0 S-C_1 S-C_2 W-C_0 W-C_1 W-C_2" intLanes=":C_0_0 :C_1_0 :C_1_1 :C_16_0 :C_4_0 :C_5_0 :C_5_1 :C_17_0 :C_8_0 :C_9_0 :C_9_1 :C_18_0 :C_12_0 :C_13_0 :C_13_1 :C_19_0" shape="-9.60,13.60 9.60,13.60 10.04,11.38 10.60,10.60 11.38,10.04 12.38,9.71 13.60,9.60 13.60,-9.60 11.38,-10.04 10.60,-10.60 10.04,-11.38 9.71,-12.38 9.60,-13.60 -9.60,-13.60 -10.04,-11.38 -10.60,-10.60 -11.38,-10.04 -12.38,-9.71 -13.60,-9.60 -13.60,9.60 -11.38,10.04 -10.60,10.60 -10.04,11.38 -9.71,12.38">
        <request index="0"  response="0000000000000000" foes="0000000001100000" cont="0"/>
        <request index="1"  response="1000000000000000" foes="1111100001100000" cont="0"/>
        <request index="2"  response="1000000000000000" foes="1111100001100000" cont="0"/>
        <request index="3"  response="1000011010000000" foes="1000011011100000" cont="1"/>
        <request index="4"  response="0000011000000000" foes="0000011000000000" cont="0"/>
        <request index="5"  response="0000011000001111" foes="1000011000001111" cont="0"/>
        <request index="6"  response="0000011000001111" foes="1000011000001111" cont="0"/>
        <request index="7"  response="0110111000001000" foes="0110111000001000" cont="1"/>
        <request index="8"  response="0000000000000000" foes="0110000000000000" cont="0"/>
        <request index="9"  response="0000000010000000" foes="0110000011111000" cont="0"/>
        <request index="10" response="0000000010000000" foes="0110000011111000" cont="0"/>
        <request index="11" response="1000000010000110" foes="1110000010000110" cont="1"/>
        <request index="12" response="0000000000000110" foes="0000000000000110" cont="0"/>
        <request index="13" response="0000111100000110" foes="0000111110000110" cont="0"/>
        <request index="14" response="0000111100000110" foes="0000111110000110" cont="0"/>
        <request index="15" response="0000100001101110" foes="0000100001101110" cont="1"/>
    </junction>
    <junction id="E" type="dead_end" x="150.00" y="0.00" incLanes="C-E_0 C-E_1 C-E_2" intLanes="" shape="150.00,0.00 150.00,-9.60 150.00,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="150.00" incLanes="C-N_0 C-N_1 C-N_2" intLanes="" shape="0.00,150.00 9.60,150.00 0.00,150.00"/>
    <junction id="S" type="dead_end" x="0.00" y="-150.00" incLanes="C-S_0 C-S_1 C-S_2" intLanes="" shape="0.00,-150.00 -9.60,-150.00 0.00,-150.00"/>
    <junction id="W" type="dead_end" x="-150.00" y="0.00" incLanes="C-W_0 C-W_1 C-W_2" intLanes="" shape="-150.00,0.00 -150.00,9.60 -150.00,0.00"/>

    <junction id=":C_16_0" type="internal" x="2.10" y="2.36" incLanes=":C_3_0 S-C_0 S-C_1" intLanes=":C_5_0 :C_5_1 :C_7_0 :C_8_0 :C_9_0 :C_9_1 :C_13_0 :C_13_1 :C_15_0"/>
    <junction id=":C_17_0" type="internal" x="2.36" y="-2.10" incLanes=":C_7_0 W-C_0 W-C_1" intLanes=":C_1_0 :C_1_1 :C_3_0 :C_9_0 :C_9_1 :C_11_0 :C_12_0 :C_13_0 :C_13_1"/>
    <junction id=":C_18_0" type="internal" x="-2.10" y="-2.36" incLanes=":C_11_0 N-C_0 N-C_1" intLanes=":C_0_0 :C_1_0 :C_1_1 :C_5_0 :C_5_1 :C_7_0 :C_13_0 :C_13_1 :C_15_0"/>
    <junction id=":C_19_0" type="internal" x="-2.36" y="2.10" incLanes=":C_15_0 E-C_0 E-C_1" intLanes=":C_1_0 :C_1_1 :C_3_0 :C_4_0 :C_5_0 :C_5_1 :C_9_0 :C_9_1 :C_11_0"/>

    <connection from="E-C" to="C-N" fromLane="0" toLane="0" via=":C_4_0" tl="C" linkIndex="4" dir="r" state="o"/>
    <connection from="E-C" to="C-W" fromLane="0" toLane="0" via=":C_5_0" tl="C" linkIndex="5" dir="s" state="o"/>
    <connection from="E-C" to="C-W" fromLane="1" toLane="1" via=":C_5_1" tl="C" linkIndex="6" dir="s" state="o"/>
    <connection from="E-C" to="C-S" fromLane="2" toLane="2" via=":C_7_0" tl="C" linkIndex="7" dir="l" state="o"/>
    <connection from="N-C" to="C-W" fromLane="0" toLane="0" via=":C_0_0" tl="C" linkIndex="0" dir="r" state="O"/>
    <connection from="N-C" to="C-S" fromLane="0" toLane="0" via=":C_1_0" tl="C" linkIndex="1" dir="s" state="O"/>
    <connection from="N-C" to="C-S" fromLane="1" toLane="1" via=":C_1_1" tl="C" linkIndex="2" dir="s" state="O"/>
    <connection from="N-C" to="C-E" fromLane="2" toLane="2" via=":C_3_0" tl="C" linkIndex="3" dir="l" state="o"/>
    <connection from="S-C" to="C-E" fromLane="0" toLane="0" via=":C_8_0" tl="C" linkIndex="8" dir="r" state="O"/>
    <connection from="S-C" to="C-N" fromLane="0" toLane="0" via=":C_9_0" tl="C" linkIndex="9" dir="s" state="O"/>
    <connection from="S-C" to="C-N" fromLane="1" toLane="1" via=":C_9_1" tl="C" linkIndex="10" dir="s" state="O"/>
    <connection from="S-C" to="C-W" fromLane="2" toLane="2" via=":C_11_0" tl="C" linkIndex="11" dir="l" state="o"/>
    <connection from="W-C" to="C-S" fromLane="0" toLane="0" via=":C_12_0" tl="C" linkIndex="12" dir="r" state="o"/>
    <connection from="W-C" to="C-E" fromLane="0" toLane="0" via=":C_13_0" tl="C" linkIndex="13" dir="s" state="o"/>
    <connection from="W-C" to="C-E" fromLane="1" toLane="1" via=":C_13_1" tl="C" linkIndex="14" dir="s" state="o"/>
    <connection from="W-C" to="C-N" fromLane="2" toLane="2" via=":C_15_0" tl="C" linkIndex="15" dir="l" state="o"/>

    <connection from=":C_0" to="C-W" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_1" to="C-S" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_1" to="C-S" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_3" to="C-E" fromLane="0" toLane="2" via=":C_16_0" dir="l" state="m"/>
    <connection from=":C_16" to="C-E" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":C_4" to="C-N" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_5" to="C-W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_5" to="C-W" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_7" to="C-S" fromLane="0" toLane="2" via=":C_17_0" dir="l" state="m"/>
    <connection from=":C_17" to="C-S" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":C_8" to="C-E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_9" to="C-N" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_9" to="C-N" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_11" to="C-W" fromLane="0" toLane="2" via=":C_18_0" dir="l" state="m"/>
    <connection from=":C_18" to="C-W" fromLane="0" toLane="2" dir="l" state="M"/>
    <connection from=":C_12" to="C-S" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_13" to="C-E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_13" to="C-E" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":C_15" to="C-N" fromLane="0" toLane="2" via=":C_19_0" dir="l" state="m"/>
    <connection from=":C_19" to="C-N" fromLane="0" toLane="2" dir="l" state="M"/>

</net>
