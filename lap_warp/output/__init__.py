"""What a trained policy gives out: rollout records (``rollout``), the
deployable network (``export``), videos (``render``) and the sim-to-sim run
in classic MuJoCo (``classic``), and the live web viewer (``web_viewer``,
drawing the loop of ``live`` with the meshes of ``model_meshes``)."""
