"""Writers of episode recordings: the MCAP record of truth and the Rerun record for eyes."""
