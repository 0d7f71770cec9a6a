<?xml version='1.0' encoding='utf-8'?>
<edges>
    <edge id="C-E" from="C" to="E" numLanes="3" speed="13.42" length="150.00" />
    <edge id="E-C" from="E" to="C" numLanes="3" speed="13.42" length="150.00" />
    <edge id="C-N" from="C" to="N" numLanes="3" speed="13.42" length="150.00" />
    <edge id="N-C" from="N" to="C" numLanes="3" speed="13.42" length="150.00" />
    <edge id="C-S" from="C" to="S" numLanes="3" speed="13.42" length="150.00" />
    <edge id="S-C" from="S" to="C" numLanes="3" speed="13.42" length="150.00" />
    <edge id="C-W" from="C" to="W" numLanes="3" speed="13.42" length="150.00" />
    <edge id="W-C" from="W" to="C" numLanes="3" speed="13.42" length="150.00" />
</edges>
