"""The scleral early-warning family: FBG force-sensing tool, vessel-following simulator, importer."""
