"""Controller layer inside MuJoCo: built from a controllers/*.toml spec plus a plan."""
