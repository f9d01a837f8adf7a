"""What a reader is given: text, JSON and JUnit, figures, how to read a verdict."""
