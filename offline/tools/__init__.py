"""Tools around a run: printable marker sheets, field-log reports and the project's plots."""
