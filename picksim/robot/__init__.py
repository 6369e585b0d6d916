"""The robot: the arm, the 9-cup suction tool, the seal test, the grasp planner, and a
pick carried out in the simulation."""
