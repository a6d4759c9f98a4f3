"""The devices on the chip's ports: the AC4490 radio modem on the SCI."""
