# Rules for the HTML pages' chart library (issue 6), included by the
# Makefile.  uPlot (MIT) is installed by npm from the pinned lock file in
# src/report/assets/ and embedded into a generated header per page writer
# (tools/embed.sh), so the pages carry it inline and open offline: the
# condition report (src/report/html.c, diagnosis wing) and the Campbell
# diagram (src/simout/campbell_html.c, simulation wing) each get their own
# header, so that neither wing includes the other.

REPORT_ASSETS   := src/report/assets
UPLOT_DIST      := $(REPORT_ASSETS)/node_modules/uplot/dist
UPLOT_JS        := $(UPLOT_DIST)/uPlot.iife.min.js
UPLOT_CSS       := $(UPLOT_DIST)/uPlot.min.css
PAGE_JS         := $(REPORT_ASSETS)/report.js
PAGE_CSS        := $(REPORT_ASSETS)/page.css
CAMPBELL_JS     := src/simout/assets/campbell.js
REPORT_ASSET_H  := $(BUILD)/gen/td_report_assets.h
CAMPBELL_ASSET_H := $(BUILD)/gen/td_modal_campbell_assets.h

# One npm ci for both files: the CSS is made by the JS file's rule.
$(UPLOT_JS): $(REPORT_ASSETS)/package.json $(REPORT_ASSETS)/package-lock.json
	npm ci --prefix $(REPORT_ASSETS) --no-audit --no-fund --loglevel=error
	touch $(UPLOT_JS) $(UPLOT_CSS)
$(UPLOT_CSS): $(UPLOT_JS)

# The pages' own style and scripts (page.css, report.js, campbell.js) are
# embedded the same way, so that they are kept, read and linted as CSS and
# JavaScript, not C strings.
$(REPORT_ASSET_H): $(UPLOT_JS) $(UPLOT_CSS) $(PAGE_CSS) $(PAGE_JS) tools/embed.sh
	sh tools/embed.sh $@ TD_REPORT_HAVE_ASSETS td_report_uplot_js=$(UPLOT_JS) \
	    td_report_uplot_css=$(UPLOT_CSS) td_report_page_css=$(PAGE_CSS) \
	    td_report_page_js=$(PAGE_JS)
$(CAMPBELL_ASSET_H): $(UPLOT_JS) $(UPLOT_CSS) $(PAGE_CSS) $(CAMPBELL_JS) tools/embed.sh
	sh tools/embed.sh $@ TD_CAMPBELL_HAVE_ASSETS td_modal_campbell_uplot_js=$(UPLOT_JS) \
	    td_modal_campbell_uplot_css=$(UPLOT_CSS) td_modal_campbell_page_css=$(PAGE_CSS) \
	    td_modal_campbell_page_js=$(CAMPBELL_JS)

$(BUILD)/src/report/html.o: $(REPORT_ASSET_H)
$(BUILD)/src/report/html.o: CPPFLAGS += -I$(BUILD)/gen
$(BUILD)/src/simout/campbell_html.o: $(CAMPBELL_ASSET_H)
$(BUILD)/src/simout/campbell_html.o: CPPFLAGS += -I$(BUILD)/gen

# Headless-Chromium check of rendered reports (tests/test_report_browser.c
# runs it; CI needs the Debian packages chromium and chromium-driver).
.PHONY: browser-check
browser-check: $(BUILD)/tests/test_report_browser $(PROGRAMS)
	BIN=$(BIN) $(BUILD)/tests/test_report_browser
