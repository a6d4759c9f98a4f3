"""The processes on loopback: `quadsitl up` (the sim and the firmware, the shell on them) and `quadsitl fly`
(the three headless, one script)."""
