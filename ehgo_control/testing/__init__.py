"""The test harness and pytest plugin for QArm controllers (yours or the shipped ones)."""
