<!-- An empty world: lights and a sky only, no obstacles (coordinates in the robot base frame,
     m); renders draw a floor under the robot (torch_rwpo.sim.render). -->
<mujoco model="empty">
  <visual>
    <global offwidth="1280" offheight="960" azimuth="200" elevation="-40"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <statistic center="0.45 0 0.4" extent="1.2"/>
  <asset>  <!-- a light sky behind the robot (a texture, not a geom: no obstacle) -->
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.92 0.94 0.97"
             rgb2="0.62 0.67 0.74" width="256" height="256"/>
  </asset>
  <worldbody>
    <light name="top" pos="0.4 0 2.0" dir="0 0 -1" diffuse="0.6 0.6 0.6"/>
  </worldbody>
</mujoco>
