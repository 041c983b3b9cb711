"""What runs on the vehicle's companion computer (docs/design.md)."""
