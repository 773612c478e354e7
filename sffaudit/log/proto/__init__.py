"""Generated protobuf module of the recording schemas (`make proto` regenerates it)."""
