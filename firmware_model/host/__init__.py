"""What runs the firmware on a PC: the `quadsitl-fw` process, its sockets and its lockstep end."""
