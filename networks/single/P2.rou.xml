<?xml version='1.0' encoding='utf-8'?>
<routes>
    <vType id="car" length="5" minGap="2.5" maxSpeed="13.42" accel="2.6" decel="4.5" sigma="0.5" carFollowModel="Krauss" />
    <flow id="E_l" type="car" begin="0" end="1800" probability="0.1" departLane="best" departSpeed="max">
        <route edges="E-C C-S" />
    </flow>
    <flow id="E_r" type="car" begin="0" end="1800" probability="0.01" departLane="best" departSpeed="max">
        <route edges="E-C C-N" />
    </flow>
    <flow id="E_s" type="car" begin="0" end="1800" probability="0.05" departLane="best" departSpeed="max">
        <route edges="E-C C-W" />
    </flow>
    <flow id="N_l" type="car" begin="0" end="1800" probability="0.025" departLane="best" departSpeed="max">
        <route edges="N-C C-E" />
    </flow>
    <flow id="N_r" type="car" begin="0" end="1800" probability="0.01" departLane="best" departSpeed="max">
        <route edges="N-C C-W" />
    </flow>
    <flow id="N_s" type="car" begin="0" end="1800" probability="0.05" departLane="best" departSpeed="max">
        <route edges="N-C C-S" />
    </flow>
    <flow id="S_l" type="car" begin="0" end="1800" probability="0.025" departLane="best" departSpeed="max">
        <route edges="S-C C-W" />
    </flow>
    <flow id="S_r" type="car" begin="0" end="1800" probability="0.01" departLane="best" departSpeed="max">
        <route edges="S-C C-E" />
    </flow>
    <flow id="S_s" type="car" begin="0" end="1800" probability="0.05" departLane="best" departSpeed="max">
        <route edges="S-C C-N" />
    </flow>
    <flow id="W_l" type="car" begin="0" end="1800" probability="0.1" departLane="best" departSpeed="max">
        <route edges="W-C C-N" />
    </flow>
    <flow id="W_r" type="car" begin="0" end="1800" probability="0.01" departLane="best" departSpeed="max">
        <route edges="W-C C-S" />
    </flow>
    <flow id="W_s" type="car" begin="0" end="1800" probability="0.05" departLane="best" departSpeed="max">
        <route edges="W-C C-E" />
    </flow>
</routes>
