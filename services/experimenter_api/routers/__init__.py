"""One router per resource of the experimenter service."""
