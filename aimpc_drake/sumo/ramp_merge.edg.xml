<edges>
  <edge id="main_up" from="main_start" to="merge_start" numLanes="2" speed="36" width="3.7"/>
  <edge id="ramp" from="ramp_start" to="merge_start" numLanes="1" speed="36" width="3.7"/>
  <edge id="merge" from="merge_start" to="ramp_end" numLanes="3" speed="36" width="3.7"/>
  <edge id="main_down" from="ramp_end" to="main_end" numLanes="2" speed="36" width="3.7"/>
</edges>
