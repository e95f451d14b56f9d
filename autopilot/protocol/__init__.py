"""The vehicle's wire formats, both directions of each, and the transport they share."""
