"""Persistence: patients, versioned parameter profiles, learning jobs and episodes."""
