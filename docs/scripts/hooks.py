"""MkDocs hooks of the site's build (``hooks:`` in mkdocs.yml).

- The notebooks are executed by mkdocs-jupyter as the site is built; they run in the quick
  mode (``CYBHAND_QUICK=1``: fewer patterns and epochs, shorter runs), which the kernels
  inherit from the build's environment. A caller's own ``CYBHAND_QUICK`` is kept.
- nbconvert's page template loads MathJax (from an empty address, as no page has any
  math): the notebook pages are written without that block, so no page carries a script
  with no source.
"""

import os
import re

#: nbconvert's MathJax block, between the comments its template writes around it.
MATHJAX_BLOCK = re.compile(r"<!-- Load mathjax -->.*?<!-- End of mathjax configuration -->", re.DOTALL)


def on_config(config):
    """Set the quick mode for the notebooks' kernels before any page is rendered."""
    os.environ.setdefault("CYBHAND_QUICK", "1")
    return config


def on_post_page(output, page, config):
    """A notebook page without nbconvert's MathJax block; other pages as they are."""
    if page.file.src_uri.endswith(".ipynb"):
        return MATHJAX_BLOCK.sub("", output)
    return output
