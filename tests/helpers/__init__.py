"""What several test modules share: floors, planners. No tests here."""
