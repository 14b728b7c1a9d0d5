"""The real arm's backend over Quanser's HIL board (card qarm_usb), and a twin of that board."""
