<?xml version='1.0' encoding='utf-8'?>
<nodes>
    <node id="C" x="0.00" y="0.00" type="traffic_light" />
    <node id="E" x="150.00" y="0.00" type="priority" />
    <node id="N" x="0.00" y="150.00" type="priority" />
    <node id="S" x="0.00" y="-150.00" type="priority" />
    <node id="W" x="-150.00" y="0.00" type="priority" />
</nodes>
