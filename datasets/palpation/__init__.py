"""Palpation family (papers/palpation-visual-inertial): force from endoscope video, IMUs, stiffness."""
