<!--
  Bridge: obstacles with height (format: docs/scenes.md, "Obstacles with height").

  15 x 9 cells of 1 m over the arena [-7.5, 7.5] x [-4.5, 4.5]; the vehicle starts at (-7, 0)
  and the goal is (7, 0). Two banks 1.6 m tall (cells x = -3 .. 3, y = 1 .. 4 and y = -4 .. -1)
  leave one corridor between them, along y = 0, the only way east. A bridge deck crosses the
  corridor from bank to bank (x = -1 .. 1, 1.6 to 1.8 m up), and a low wall 0.4 m tall runs
  across the whole arena at x = -5.

  The vehicle rungs fly at the altitude, 1 m; an obstacle blocks where it meets the flight band,
  0.5 to 1.5 m (the altitude +- the clearance, 0.5 m). The banks meet it and block their cells;
  the deck lies above it and the low wall below it, so the vehicle flies under the one and over
  the other, and their cells stay free: the goal is 14 moves east, through the corridor. Were
  every obstacle full height, the low wall would fence the start in and the deck would shut the
  corridor.
  Check with: mfrl scene check bridge
-->
<mujoco model="bridge">
  <custom>
    <numeric name="mfrl:arena" data="-7.5 -4.5 7.5 4.5"/>
    <numeric name="mfrl:cell_size" data="1"/>
    <numeric name="mfrl:altitude" data="1.0"/>
    <numeric name="mfrl:clearance" data="0.5"/>
    <numeric name="mfrl:rewards" data="50 -1 -20"/>
  </custom>

  <statistic center="0 0 1" extent="10"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="-120" elevation="-35"/>
    <quality shadowsize="8192"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <!-- One checker square per 1 m cell; the floor's edges are the arena's. -->
    <texture type="2d" name="cells" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="cells" texture="cells" texuniform="true" texrepeat="1 1"
              reflectance="0.2"/>
    <material name="bank" rgba="0.70 0.62 0.45 1"/>
    <material name="deck" rgba="0.62 0.62 0.66 1"/>
    <material name="low_wall" rgba="0.85 0.85 0.80 1"/>
  </asset>

  <default>
    <default class="floor">
      <geom type="plane" material="cells" condim="3"/>
    </default>
    <default class="marker">
      <site type="cylinder" size="0.35 0.01" group="1"/>
    </default>
    <!-- Everything in this class is an obstacle, at level 0 and up. -->
    <default class="obstacle">
      <geom type="box" condim="3" group="0" material="bank"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 20" dir="0 0 -1" directional="true" castshadow="true"/>
    <geom name="floor" class="floor" size="7.5 4.5 0.05"/>

    <site name="start" class="marker" pos="-7 0 0.01" rgba="0.2 0.8 0.3 0.8"/>
    <site name="goal" class="marker" pos="7 0 0.01" rgba="1.0 0.8 0.1 0.8"/>

    <!-- 1.6 m tall: they meet the flight band and block. -->
    <geom name="bank_north" class="obstacle" pos="0 2.5 0.8" size="3.5 2 0.8"/>
    <geom name="bank_south" class="obstacle" pos="0 -2.5 0.8" size="3.5 2 0.8"/>
    <!-- 1.6 to 1.8 m up, resting on the banks: above the band, flown under. -->
    <geom name="deck" class="obstacle" pos="0 0 1.7" size="1 2.5 0.1" material="deck"/>
    <!-- 0.4 m tall: below the band, flown over. -->
    <geom name="low_wall" class="obstacle" pos="-5 0 0.2" size="0.2 4.5 0.2" material="low_wall"/>
  </worldbody>
</mujoco>
