"""`hdes serve`: a web page and a JSON API for trying a model in the browser (`pip install 'hdes[serve]'`)."""
