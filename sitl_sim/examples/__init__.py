"""Example ground-station scripts for the emulator."""
