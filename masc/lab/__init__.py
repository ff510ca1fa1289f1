"""The application layer: process table, trials, sessions, studies, metrics, commands."""
