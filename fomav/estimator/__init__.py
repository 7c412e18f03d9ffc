"""State estimation: attitude (Mahony), the gyro-derivative filter, and friends."""
