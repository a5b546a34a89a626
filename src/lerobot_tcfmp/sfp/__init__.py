"""Streaming Flow Policy (SFP), the TC-FMP paper's fastest baseline, as the LeRobot policy type `sfp`."""
