"""The paper's comparison: experiments over seeds, statistics, tables, figures and the report."""
