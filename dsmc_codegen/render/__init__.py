"""Stage three: C text. The Jinja2 environment over ``templates/``, literals, the header
comment with its config line, the controller header and the file set with the runtime."""
