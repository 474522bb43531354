"""Reports: JSON assembly and schema, terminal summaries, plots (drawing only), HTML."""
