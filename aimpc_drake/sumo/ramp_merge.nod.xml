<nodes>
  <node id="main_start" x="-500" y="0"/>
  <node id="ramp_start" x="-250" y="-40"/>
  <node id="merge_start" x="-100" y="0" radius="0"/>
  <node id="ramp_end" x="95" y="0" radius="0"/>
  <node id="main_end" x="5000" y="0"/>
</nodes>
