"""The endovascular family's data (papers/endovascular-cnn-navigation): the robot's five actions,
procedural vessel phantoms, the MuJoCo guidewire physics, the DSA-like renderer, the cases, the
expert planner, the demonstration simulator, the store schema and the importer of real recordings."""
