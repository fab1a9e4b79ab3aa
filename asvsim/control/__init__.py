"""Control: heading PD, speed loop, thrust allocation; gain design with python-control."""
