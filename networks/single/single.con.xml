<?xml version='1.0' encoding='utf-8'?>
<connections>
    <connection from="E-C" to="C-N" fromLane="0" toLane="0" />
    <connection from="E-C" to="C-S" fromLane="2" toLane="2" />
    <connection from="E-C" to="C-W" fromLane="0" toLane="0" />
    <connection from="E-C" to="C-W" fromLane="1" toLane="1" />
    <connection from="N-C" to="C-E" fromLane="2" toLane="2" />
    <connection from="N-C" to="C-S" fromLane="0" toLane="0" />
    <connection from="N-C" to="C-S" fromLane="1" toLane="1" />
    <connection from="N-C" to="C-W" fromLane="0" toLane="0" />
    <connection from="S-C" to="C-E" fromLane="0" toLane="0" />
    <connection from="S-C" to="C-N" fromLane="0" toLane="0" />
    <connection from="S-C" to="C-N" fromLane="1" toLane="1" />
    <connection from="S-C" to="C-W" fromLane="2" toLane="2" />
    <connection from="W-C" to="C-E" fromLane="0" toLane="0" />
    <connection from="W-C" to="C-E" fromLane="1" toLane="1" />
    <connection from="W-C" to="C-N" fromLane="2" toLane="2" />
    <connection from="W-C" to="C-S" fromLane="0" toLane="0" />
</connections>
