"""TensorDict keys, replay buffers and their inspection."""
