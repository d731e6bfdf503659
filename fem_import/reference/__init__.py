"""The reference LIDAR telescope satellite deck (study §2)."""
