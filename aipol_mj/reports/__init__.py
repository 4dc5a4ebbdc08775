"""What a reproduction shows: the figures and CSV tables of each experiment (`figures`), the
paper's claims beside the measurements with a verdict each (`claims`), results.md and the
timings of every invocation (`results`), the same report as one offline HTML page (`html`) and
the videos of the agent's episodes (`videos`)."""
