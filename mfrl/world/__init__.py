"""What every simulator of the ladder shares: the world it flies in.

* :mod:`mfrl.world.scene`: the scene file (arena, start, goal, rewards, obstacles with levels)
  and its loading and checking;
* :mod:`mfrl.world.grid`: the occupancy grid, a rung's discrete state space;
* :mod:`mfrl.world.compose`: the MuJoCo model of one level's world with the vehicle in it;
* :mod:`mfrl.world.wind`: the wind field (steady wind, gusts, Dryden turbulence).

The grid rung, the MuJoCo rungs, the MAVLink vehicle of ``mfrl sitl``, the Gymnasium
environments, the renderer and batch GPQ all read the world from here; nothing here knows of
rungs, learners or links. Import the submodules themselves (this package imports none of them, so
``mfrl.world.grid`` does not load MuJoCo).
"""
