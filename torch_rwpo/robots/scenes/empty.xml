<!-- An empty world: lights only, no obstacles (coordinates in the robot base frame, m). -->
<mujoco model="empty">
  <visual>
    <global offwidth="1280" offheight="960" azimuth="200" elevation="-40"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <statistic center="0.45 0 0.4" extent="1.2"/>
  <worldbody>
    <light name="top" pos="0.4 0 2.0" dir="0 0 -1" diffuse="0.6 0.6 0.6"/>
  </worldbody>
</mujoco>
