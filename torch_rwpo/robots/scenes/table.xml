<!-- The disentangling table of thesis chapter 4 (Fig. 4.1, 4.3): a table, and two U-shapes
     with an S-shape hanging on each, as boxes and capsules.

     Coordinates are in the robot base frame (m): the table top is z = 0 and the iiwa base
     stands on it at the origin. The U-shapes stand at the far edge of the table, in front
     of and to either side of the iiwa task (start (0.45, -0.35, 0.45), grasp
     (0.65, 0, 0.15), place (0.45, 0.35, 0.45)), clear of the arm on that task.
     torch_rwpo.sim attaches the robot to this world and makes every geom here an obstacle:
     its contacts with the robot are reported. -->
<mujoco model="disentangling table">
  <visual>
    <global offwidth="1280" offheight="960" azimuth="200" elevation="-40"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <statistic center="0.45 0 0.2" extent="1.35"/>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.92 0.94 0.97"
             rgb2="0.62 0.67 0.74" width="256" height="256"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68"
             width="256" height="256"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
    <material name="wood" rgba="0.62 0.45 0.3 1"/>
    <material name="metal" rgba="0.25 0.35 0.55 1"/>
    <material name="hook" rgba="0.85 0.75 0.15 1"/>
  </asset>
  <default>
    <default class="u">
      <geom type="capsule" size="0.012" material="metal"/>
    </default>
    <default class="s">
      <geom type="capsule" size="0.006" material="hook"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0.4 0 2.0" dir="0 0 -1" diffuse="0.6 0.6 0.6"/>
    <geom name="floor" type="plane" pos="0 0 -0.74" size="3 3 0.05" material="floor"/>
    <body name="table">
      <geom name="table_top" type="box" pos="0.45 0 -0.02" size="0.7 0.8 0.02" material="wood"/>
      <geom name="table_leg_1" type="box" pos="-0.2 -0.75 -0.39" size="0.03 0.03 0.35"
            material="wood"/>
      <geom name="table_leg_2" type="box" pos="-0.2 0.75 -0.39" size="0.03 0.03 0.35"
            material="wood"/>
      <geom name="table_leg_3" type="box" pos="1.1 -0.75 -0.39" size="0.03 0.03 0.35"
            material="wood"/>
      <geom name="table_leg_4" type="box" pos="1.1 0.75 -0.39" size="0.03 0.03 0.35"
            material="wood"/>
    </body>
    <!-- A U-shape: an upturned U (two posts and a bar along y, 0.30 m high); its S-shape
         hangs from the middle of the bar, in the x-z plane: a hook over the bar, then a
         lower hook opening the other way. -->
    <body name="u_right" pos="0.85 -0.35 0">
      <geom name="u_right_post_1" class="u" fromto="0 -0.1 0 0 -0.1 0.3"/>
      <geom name="u_right_post_2" class="u" fromto="0 0.1 0 0 0.1 0.3"/>
      <geom name="u_right_bar" class="u" fromto="0 -0.1 0.3 0 0.1 0.3"/>
      <body name="s_right" pos="0 0 0.3">
        <geom name="s_right_1" class="s" fromto="0.028 0 -0.02 0.028 0 0.015"/>
        <geom name="s_right_2" class="s" fromto="0.028 0 0.015 0 0 0.03"/>
        <geom name="s_right_3" class="s" fromto="0 0 0.03 -0.028 0 0.015"/>
        <geom name="s_right_4" class="s" fromto="-0.028 0 0.015 -0.028 0 -0.03"/>
        <geom name="s_right_5" class="s" fromto="-0.028 0 -0.03 0.028 0 -0.09"/>
        <geom name="s_right_6" class="s" fromto="0.028 0 -0.09 0.028 0 -0.135"/>
        <geom name="s_right_7" class="s" fromto="0.028 0 -0.135 0 0 -0.15"/>
        <geom name="s_right_8" class="s" fromto="0 0 -0.15 -0.028 0 -0.135"/>
        <geom name="s_right_9" class="s" fromto="-0.028 0 -0.135 -0.028 0 -0.11"/>
      </body>
    </body>
    <body name="u_left" pos="0.85 0.35 0">
      <geom name="u_left_post_1" class="u" fromto="0 -0.1 0 0 -0.1 0.3"/>
      <geom name="u_left_post_2" class="u" fromto="0 0.1 0 0 0.1 0.3"/>
      <geom name="u_left_bar" class="u" fromto="0 -0.1 0.3 0 0.1 0.3"/>
      <body name="s_left" pos="0 0 0.3">
        <geom name="s_left_1" class="s" fromto="0.028 0 -0.02 0.028 0 0.015"/>
        <geom name="s_left_2" class="s" fromto="0.028 0 0.015 0 0 0.03"/>
        <geom name="s_left_3" class="s" fromto="0 0 0.03 -0.028 0 0.015"/>
        <geom name="s_left_4" class="s" fromto="-0.028 0 0.015 -0.028 0 -0.03"/>
        <geom name="s_left_5" class="s" fromto="-0.028 0 -0.03 0.028 0 -0.09"/>
        <geom name="s_left_6" class="s" fromto="0.028 0 -0.09 0.028 0 -0.135"/>
        <geom name="s_left_7" class="s" fromto="0.028 0 -0.135 0 0 -0.15"/>
        <geom name="s_left_8" class="s" fromto="0 0 -0.15 -0.028 0 -0.135"/>
        <geom name="s_left_9" class="s" fromto="-0.028 0 -0.135 -0.028 0 -0.11"/>
      </body>
    </body>
  </worldbody>
</mujoco>
